"""``python -m fmus.native.core``: build the native core (:func:`fmus.native.core.main`)."""

import sys

from fmus.native.core import main

sys.exit(main())

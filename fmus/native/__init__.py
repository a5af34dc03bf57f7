"""Native (C) blocks: the compiled core of the catalogue's laws and, around it, native FMUs.

``fmus/native/core``: one C99 source per block and the generic interface ``block.h``,
held to the Python blocks bit for bit (``docs/design.md``, "The native core");
:mod:`fmus.native.layout` generates each block's flat layout header from the catalogue;
:mod:`fmus.native.core` builds the shared library and loads it with ctypes.
"""

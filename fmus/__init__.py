"""The FMI 2.0 co-simulation FMUs of the paper's loop, built with pythonfmu.

One slave script per FMU (:mod:`fmus.XYStage`, :mod:`fmus.AccelerationDOB`,
:mod:`fmus.SlidingModeContour`, :mod:`fmus.TrajectoryReference`) declares the ports and
parameters of its ``components`` block through :mod:`fmus._slave`; :mod:`fmus.build`
packs each script with a content-tagged copy of ``components`` into an ``.fmu`` and
completes its model description; :mod:`fmus.portdoc` prints the port tables of
``docs/fmus.md`` from the built model descriptions.

The scripts are not imported by the project at run time: they run inside the FMUs.
"""

#: The FMUs, in the order they are built and documented.
FMU_NAMES = ("XYStage", "AccelerationDOB", "SlidingModeContour", "TrajectoryReference")

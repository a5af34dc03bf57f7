"""The SSP 1.0 archive of the paper's loop: its layout, names and schema, shared by
:mod:`~orchestration.interop.ssp_write` (export), :mod:`~orchestration.interop.ssp_read`
(reading back, checked) and :mod:`~orchestration.interop.ssp_run` (running).

An exported ``system.ssp`` is self-contained::

    system.ssp
    ├── SystemStructure.ssd          the system: elements, connectors, connections,
    │                                parameter values, units, default experiment
    └── resources/
        ├── TrajectoryReference.fmu  plays the reference table (its own resources/reference.csv)
        ├── SlidingModeContour.fmu
        ├── AccelerationDOB.fmu
        ├── XYStage.fmu
        ├── reference.csv            the same table, carried beside the FMUs for the results
        └── reference.csv.json       its sidecar (provenance, sample count)

What the SSD holds, and why in that form:

- one ``ssd:Component`` per block, listed in the declared Gauss-Seidel order
  (Reference, Contour, Controller, Plant; :func:`read_ssp` takes the order from there);
- typed ``ssd:Connector`` s for every input, output and parameter of each FMU
  (``ssc:Real`` with its ``unit``, ``ssc:Integer``, ``ssc:Boolean``, ``ssc:String``);
- the connections of Fig. 4, with the reference signals coming from the Reference
  component (no external inputs: every tool can run the file as it is);
- every parameter value of every component (the system's values, the FMU's start value
  for the rest) in ONE ``ssd:ParameterBinding`` per component with an inline
  ``ssv:ParameterSet``, and every component's set has the same name,
  :data:`PARAMETER_SET`: libcosim applies the first binding of each component (its default
  set), engines that apply a parameter set by name find every component's values under
  that one name;
- ``ssd:Units`` for every unit used;
- ``ssd:DefaultExperiment`` with ``startTime`` and ``stopTime`` and the communication step
  as libcosim reads it: the annotation ``com.opensimulationplatform`` with
  ``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize`` (libcosim's ``ssp_parser.cpp``;
  SSP 1.0 itself has no step-size attribute).  ``stopTime`` is the TrajectoryReference
  FMU's own default stop time: a tool that takes it from the FMU runs as many steps.

The archive is validated against the SSP 1.0 schema that fmpy ships
(``fmpy/ssp/schema/SystemStructureDescription.xsd``) when written and when read, and read
with fmpy's reader (:func:`fmpy.ssp.ssd.read_ssd`), plus what that reader leaves out: the
connector types, the default experiment with libcosim's step annotation, connection
transformations.  :func:`read_ssp` refuses a corrupt or incomplete archive with an
:class:`SSPError` naming the element (a member failing its CRC, a component whose FMU is
missing, a connector the FMU does not have or of the wrong type, a connection to an
unknown connector, a parameter of the wrong type or outside its block's domain).
:func:`run_ssp` runs an archive with the project's master or libcosim.
"""

from __future__ import annotations

from pathlib import Path

import fmpy
from lxml import etree

from components.roles import REFERENCE
from components.values import KINDS
from orchestration.engines.foreign import TABLE_IN_ARCHIVE
from orchestration.interop import (
    InteropError,
)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "cf": "https://github.com/contouring-fmus/open-inputs",
}
#: The annotation type libcosim reads the fixed step size from.
OSP_ANNOTATION = "com.opensimulationplatform"
#: The annotation (in ``ssd:DefaultExperiment``) listing the inputs the system leaves
#: unconnected on purpose (``cf:OpenInputs/cf:OpenInput name="Controller.i_c.x"``): a loop with its
#: contour role empty. Any other input no connection feeds is refused when read.
OPEN_INPUTS_ANNOTATION = "org.contouring-fmus.open-inputs"
SSD_NAME = "SystemStructure.ssd"
#: The name of the one parameter set every component's values are in.
PARAMETER_SET = "parameters"
#: Name of the component playing the reference table (its role's).
REFERENCE_COMPONENT = REFERENCE
#: The reference table the archive carries beside the FMUs (the container's layout too).
TABLE_IN_SSP = TABLE_IN_ARCHIVE
SCHEMA = Path(fmpy.__file__).resolve().parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
#: SSP connector / parameter type elements by FMI 2.0 type.
SSP_TYPES = tuple(KINDS)
FMU_TYPE = "application/x-fmu-sharedlibrary"


class SSPError(InteropError):
    """An SSP cannot be written, read or run; the message names the element and what was expected."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def validate_ssd(root: etree._Element) -> None:
    """Validate an SSD tree against fmpy's SSP 1.0 schema.

    Raises
    ------
    SSPError
        Naming each schema violation with its line and element.
    """
    schema = etree.XMLSchema(file=str(SCHEMA))
    if not schema.validate(root):
        problems = "; ".join(f"line {e.line}: {e.message}" for e in schema.error_log)
        raise SSPError(f"{SSD_NAME} does not validate against the SSP 1.0 schema: {problems}")


"""auv-cosim: co-simulation master, scenarios, sweeps, Taguchi tuning and exports of the AUV toolkit.

The one installed package (the repository's orchestrator/ folder); its subpackages
``auv_cosim.models`` (models/: the physics and control laws, pure numpy) and
``auv_cosim.fmus`` (fmus/: the PythonFMU slaves) are installed inside it. Importing it
imports nothing else: ``python -m auv_cosim`` and the ``auv-cosim`` script start with
:mod:`auv_cosim.__main__`.
"""

"""File input and output.

* :mod:`.reading`: bounded, strict reading of input files (UTF-8, YAML 1.2 core, limits);
* :mod:`.writing`: atomic writes that never follow a planted symlink.
"""

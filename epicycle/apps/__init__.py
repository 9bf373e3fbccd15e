"""Applications: the ``epicycle`` command line and the tools built on the library."""

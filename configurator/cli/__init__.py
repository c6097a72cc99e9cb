"""The ``configurator`` command line."""

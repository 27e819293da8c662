"""The ``arlight`` command line, one module per verb."""

"""The user-facing workbench: the ``pvp-workbench`` command line and the browser views."""

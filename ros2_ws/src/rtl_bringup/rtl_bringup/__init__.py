"""Bring-up of the rtl stack: the `rtl` command line and the demo."""

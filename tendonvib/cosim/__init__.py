"""Co-simulation of the vibrator FMUs with the DAQ and digital blocks (issue 3, not yet built)."""

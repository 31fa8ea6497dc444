"""Post-flight: the inspection of a recorded flight and its report."""

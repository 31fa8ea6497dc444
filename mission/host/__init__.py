"""Host: the hook specifications, the plugin manager that loads and checks plugins, and the perception pipeline."""

"""Tree: the stages a mission may list, the behaviours and failsafes, and the compiler that builds the tree."""

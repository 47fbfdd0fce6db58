"""In-process closed loop (``spacebot sim``): the node graph's cores, in its order."""

"""State estimation: the grid Bayesian filter over (robot type, viewpoint) and its degree of belief."""

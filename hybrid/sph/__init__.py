"""SPH gas dynamics: kernels, tree neighbour search, density (h-rho), forces, EOS, timestep."""

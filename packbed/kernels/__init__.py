"""Pure numba kernels: arrays and scalars in, arrays out. No I/O, no MPI, no configuration."""

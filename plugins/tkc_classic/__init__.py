"""Built-in classical plugins: dense SIFT descriptors, argmax correspondence, rigid solvers."""

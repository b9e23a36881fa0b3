"""Pure numerics, without Drake's systems framework: the grasp and its frames, collision
surfaces and the k-NN regressor, the Gaussian process and the optimizers (docs/architecture.md)."""

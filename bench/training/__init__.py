"""Learning curves on the tabletop scenes: PPO trained on the scene's own reward, on
the service's rewards (default and ``paper`` filter), on a per-step VLM-score
reward, and a random policy as the floor (the paper's Fig. 5, Section 4.1).
``python -m bench.training --help``; README.md says what each file is."""

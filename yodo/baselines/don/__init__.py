"""Dense Object Nets (Florence, Manuelli and Tedrake 2018) as the paper's DON and DON BC baselines."""

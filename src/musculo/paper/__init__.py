"""The paper: its claims judged on runs, and the reproduction of its figures."""

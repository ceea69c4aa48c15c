"""gnn_rl_nav.core."""

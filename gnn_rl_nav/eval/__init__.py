"""gnn_rl_nav.eval."""

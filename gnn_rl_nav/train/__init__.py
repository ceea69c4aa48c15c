"""gnn_rl_nav.train."""

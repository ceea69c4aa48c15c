"""gnn_rl_nav.sim."""

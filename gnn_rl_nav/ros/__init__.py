"""gnn_rl_nav.ros."""

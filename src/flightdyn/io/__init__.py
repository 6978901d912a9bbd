"""Writers and plots (used by the CLI and campaigns, never by the physics)."""

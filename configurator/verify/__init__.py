"""`configurator verify`: an independent re-derivation of a run's front from its URDFs (pinocchio, coal)."""

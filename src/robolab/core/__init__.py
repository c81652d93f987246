"""Pure math of robolab: motor model, specs, design, analysis. Never imports viser or pinocchio."""

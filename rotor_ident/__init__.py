"""rotor_ident: recursive least-squares identification (pure cores) and its node."""

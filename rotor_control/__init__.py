"""rotor_control: control laws (pure cores) and controller nodes."""

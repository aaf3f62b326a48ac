"""Dynamic identification: inertial parameters, friction, offsets and rotor inertia from recordings."""

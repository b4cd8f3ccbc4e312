"""The nonlinear 68-bus plant in C and the builder of its FMI 2.0 FMU."""

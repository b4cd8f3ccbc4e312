"""The nonlinear 68-bus plant: its C model (``src/``), the FMU it is packed into, and the way into it.

``builder`` compiles the C model (cached by compiler and flags) and packs
the FMI 2.0 FMU (Model Exchange and Co-Simulation) for a solved operating
point; ``layout`` writes the model description from the model's own state
table; ``opfile`` the operating point the FMU initializes from;
``fmucache`` keeps one FMU per operating point; ``instance`` is the one
wrapper through which the bridge, the linearization and the tests step the
FMU (value references by name, the FMU's messages in every error).
"""

"""One landing of the FLLWR in MuJoCo: ``simulate`` (conditions + parameters → model → loop → result and
metrics), ``loop`` (the compiled tick sequence), ``stopping`` (when a landing ends), ``result``,
``metrics``, ``options``, ``batch`` (many landings), ``rig`` (the paper's test rig)."""

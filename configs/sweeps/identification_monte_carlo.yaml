# Identification Monte Carlo (`make sweeps`): 100 noise seeds of the optimised excitation, the plant
# reduced to what the identification model represents (every truth effect off but the Coulomb
# friction, which the model has), identified with the campaign's options and without validation.
# The table holds per seed and base parameter the estimate, its sigma and the normalised error
# (estimate - truth) / sigma, where the truth is the preset's nominal base parameters (the plant
# reduced so is the nominal model); normalised_error_summary.csv holds, per parameter and overall,
# the fraction of seeds whose truth lies within 3 sigma and the RMS of the normalised errors
# (about 0.997 and 1 when the reported uncertainty is honest).
output: ../../campaign/sweeps/identification_monte_carlo
stages:
  - name: run
    command: simulate
    config: ../campaign/simulate_excitation_optimal_pd.yaml
    set:
      effects: {leg_spread: false, stribeck: false, force_ripple: false, current_loop: false,
                cardan_friction: false, cable_drag: false, random_force: false, coulomb: true}
  - name: identify
    command: identify
    config: ../campaign/identify.yaml
    set: {validation: []}
    inputs: {"measurements[0].measurement": run}
points:
  seeds: {keys: [run.seed], count: 100, first: 1000}
figures:
  - {name: estimate, stage: identify, quantity: estimate}
  - {name: sigma, stage: identify, quantity: std}
  - {name: normalised_error, stage: identify, quantity: normalised_error}
  - {name: condition_number, stage: identify, quantity: condition_number}

# Deliberately inconsistent: two effort sources impose effort on the same 0-junction.
# Loading works; assign_causality() must raise CausalityError naming Se1 and Se2.
name: conflict_two_sources
description: Two voltage sources in parallel on one node (a causal conflict).

parameters:
  resistance:
    {value: 1.0, unit: ohm, description: "Load resistance", min: 0.0, min_exclusive: true,
     max: 1.0e6}

elements:
  Se1: {type: Se, role: command, input: voltage, value: 0.0}
  Se2: {type: Se, role: fixed, input: second_voltage, value: 1.0}
  j0: {type: "0"}
  R1: {type: R, parameter: resistance}

bonds:
  - {from: Se1, to: j0}
  - {from: Se2, to: j0}
  - {from: j0, to: R1}

outputs:
  node_voltage: {effort: j0, unit: V}

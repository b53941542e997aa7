# Ablation: the paper's GA with a penalty of 300 per MAV that exits the arena (mean per test).
fitness:
  exit_penalty: 300.0

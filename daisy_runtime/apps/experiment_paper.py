"""The paper's Tables II and III, the figures the experiments are set beside."""

# The paper's numbers (Section V, Tables II and III; ../shared/robot/daisy-facts.md).
PAPER = {
    "obstacles": {
        "open-loop": {"time_s": 83.2, "failed_footholds": 10, "control_hz": 50},
        "adaptive": {"time_s": 86.6, "failed_footholds": 0, "control_hz": 50},
    },
    "stairs": {
        "open-loop": {
            "17deg_s": (151.2, 4.58),
            "17deg_success": 1.0,
            "26deg_s": (140.3, 30.62),
            "26deg_success": 0.6,
            "acc_mean": (0.0698, 0.0181),
            "acc_peak": 1.0632,
        },
        "adaptive": {
            "17deg_s": (117.4, 8.89),
            "17deg_success": 1.0,
            "26deg_s": (109.2, 16.87),
            "26deg_success": 1.0,
            "acc_mean": (0.0611, 0.0132),
            "acc_peak": 0.6803,
        },
    },
}

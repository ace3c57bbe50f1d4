"""DAgger-style closed-loop data aggregation (ROS-free core; ``vtt-dagger`` in :mod:`vtt_ros.dagger.cli`, its
rounds in :mod:`vtt_ros.dagger.rounds`).

One round: the current policy drives closed-loop in world-sim on *training* maps
(:mod:`vtt_ros.dagger.rollout`, the nodes' core functions in one process), the visited states are written as
logs in the expert-log bag format, relabelled by the OSQP recovery expert (:mod:`vtt_ros.dagger.relabel`),
aggregated with the original data split by map (:mod:`vtt_ros.dagger.aggregate`) and the policy is fine-tuned
from its own checkpoint (:mod:`vtt_ros.dagger.finetune`).
"""

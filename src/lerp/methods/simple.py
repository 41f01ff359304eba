"""Table 1's reference rows as methods: BC (the policy cloned from the demonstrations, Bain and Sammut 1995)
and the uniform random policy, each evaluated by the same eval stage as every learner (every run's
report shows both beside its learner too)."""

from __future__ import annotations

from lerp.pipeline.method import Method

METHODS = (
    Method("bc", "BC (Bain and Sammut 1995): the demonstrations cloned by regression, early stopping; no reward",
           ("demonstrator", "demos", "unseen", "bc", "eval"), policy_stage="bc", reward_stage=None,
           one_policy_mode=True),
    Method("random", "Random: uniform actions (Table 1's lower reference)", ("demonstrator", "demos", "unseen",
                                                                             "bc", "eval"),
           policy_stage=None, reward_stage=None, one_policy_mode=True),
)

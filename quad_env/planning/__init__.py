"""References and flip plans: the paper's reference generators and the time-optimal flip planner."""

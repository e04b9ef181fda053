"""The Gymnasium envs (torque, residual, joint PD), their observations, rewards, tasks and vector workers."""

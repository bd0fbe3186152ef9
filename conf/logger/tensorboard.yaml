# TensorBoard as well as CSV (torchrl's TensorboardLogger): tensorboard --logdir RUN/tensorboard
backend: tensorboard
init_timeout_s: 30.0

# constant learning rate (optim.lr)

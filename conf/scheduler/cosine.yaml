# learning rate from optim.lr down to eta_min over trainer.max_epochs, set at the start of each
# epoch from its number (train/schedules.py; Loshchilov and Hutter 2017, without restarts)
_target_: train.schedules.Cosine
_partial_: true
epochs: ${trainer.max_epochs}
eta_min: 1.0e-5

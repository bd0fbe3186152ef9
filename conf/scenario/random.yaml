# N hunters at random positions (scaling studies): scenario.n_hunters=16
name: random
n_hunters: 4
random_margin: 20.0

# A scenario file for sweep tests with the fake run function (never loaded by it).
name: sweep-tiny
seed: 1234

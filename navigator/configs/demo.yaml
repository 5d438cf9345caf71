# The demo's evaluation (`make demo`): 4 small-world test houses x 1 episode, four methods with the
# detector, figures of one episode, with the demo's own export.
export: data/demo/export
out: data/demo/eval
world: small
houses: 4
episodes_per_house: 1
methods: [RandomExp, FrontierExp, Ours-CF, Oracle]
semantics: [detector]
figures: 1

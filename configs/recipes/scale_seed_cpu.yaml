# scale_cpu's 1,200-episode clone on other seeds (network initialisation and dropout; the
# expert data, its order and the val episodes stay): how much of the data-scaling curve's
# spread on val128 is one seed's luck. Run with --seed 1 2; stage 1, the perception
# network and the expert data are scale_cpu's, reused.
defaults: [scale_cpu]
description: expert data at scale, the 1,200-episode clone on more seeds (CPU)
seeds: [1, 2]
stages:
  clone4800: null
  clone10000: null
  val4800: null
  val10000: null
  clone4800_p40: null
  val4800_p40: null
  clone2400_p40: null
  val2400_p40: null
  clone10000_s3000: null
  val10000_s3000: null
report:  # the base's other rows are removed with their stages
  table: {"4,800 episodes": null, "10,000 episodes": null, "2,400 episodes, 40 passes": null,
          "4,800 episodes, 40 passes": null, "10,000 episodes, 3,000 steps": null}

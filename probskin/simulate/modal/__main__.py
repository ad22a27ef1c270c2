"""``python -m probskin.simulate.modal``: the amplitude check of the docs (:mod:`.check`)."""

from probskin.simulate.modal.check import main

main()

"""The deployment planner (``vlcsim plan``): where the LEDs go and at which frequencies, so that
positioning works over the floor for the phones people carry (``docs/plan.md``).

Modules, one concern each, in the order they are used:

* :mod:`~vlcsim.plan.room`: the room (a bundled scene, a population config or a size ``LxWxH``)
  and a layout (LED positions on the ceiling);
* :mod:`~vlcsim.plan.channels`: a channel plan that :func:`vlcsim.detect.plans.check_plan` finds
  safe for every camera over its exposure range, and the LEDs' channels (co-visible LEDs differ);
* :mod:`~vlcsim.plan.model`: the predictive model per floor point and hand-held phone pose:
  decodable tags in view, the predicted position error, coverage;
* :mod:`~vlcsim.plan.optimise`: a layout of N LEDs on a mounting grid that beats a regular grid;
* :mod:`~vlcsim.plan.check`: the rendered check (render → sensor → detect → PnP at K points);
* :mod:`~vlcsim.plan.maps`: PNG maps of coverage, tags in view and predicted error;
* :mod:`~vlcsim.plan.planner`: the run (settings → the ``vlcsim-plan`` document).
"""

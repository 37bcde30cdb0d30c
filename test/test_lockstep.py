"""The traction controller's lockstep wait (core/lockstep.py)."""
from chugo_vehicle.core.lockstep import inputs_ready


def test_waits_for_the_reference_stamped_from_the_previous_sample():
    """The sample at 0.02 needs a reference stamped in [0.01, 0.02): not older, not newer."""
    assert inputs_ready([], [], 0.02, None, False)            # the first sample never waits
    assert not inputs_ready([(0.0, None)], [], 0.02, 0.01, False)
    assert not inputs_ready([(0.02, None)], [], 0.02, 0.01, False)
    assert inputs_ready([(0.0, None), (0.01, None)], [], 0.02, 0.01, False)


def test_load_allocation_also_waits_for_the_configuration():
    """With the load allocation the previous sample's configuration must be there too."""
    refs = [(0.01, None)]
    assert not inputs_ready(refs, [(0.0, None)], 0.02, 0.01, True)
    assert inputs_ready(refs, [(0.01, None)], 0.02, 0.01, True)
    assert inputs_ready(refs, [], 0.02, 0.01, False)

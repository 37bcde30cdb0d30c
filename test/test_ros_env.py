"""Domain reservation: parallel processes never get the same ROS domain id."""
import subprocess
import sys

from chugo_vehicle.ros_env import release_domain_id, reserve_domain_id


def test_a_held_domain_is_not_handed_out_again(tmp_path):
    domains = range(120, 123)
    first = reserve_domain_id(domains, lock_dir=tmp_path)
    second = reserve_domain_id(domains, lock_dir=tmp_path)
    assert first != second and {first, second} <= set(domains)
    release_domain_id(first)
    release_domain_id(second)


def test_another_process_skips_the_domains_this_one_holds(tmp_path):
    domains = range(200, 202)
    held = reserve_domain_id(domains, lock_dir=tmp_path)
    code = ('from chugo_vehicle.ros_env import reserve_domain_id; '
            f'print(reserve_domain_id(range(200, 202), lock_dir={str(tmp_path)!r}))')
    other = int(subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                               check=True).stdout)
    assert other != held and other in domains
    release_domain_id(held)
    again = int(subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                               check=True).stdout)
    assert again in domains  # the exited process released its lock; ours too


def test_when_every_domain_is_held_an_id_of_the_range_is_still_returned(tmp_path):
    held = reserve_domain_id(range(50, 51), lock_dir=tmp_path)
    assert reserve_domain_id(range(50, 51), lock_dir=tmp_path) == held == 50
    release_domain_id(held)

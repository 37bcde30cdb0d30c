"""The ROS environment: loopback-only DDS, the Fast DDS profiles file, domain reservation."""
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
from xml.etree import ElementTree

import pytest

from chugo_vehicle.paths import config_path
from chugo_vehicle.ros_env import (DDS_PROFILES_ENV, DDS_PROFILES_NAMES, release_domain_id,
                                   reserve_domain_id, ros_environment)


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


def test_the_environment_names_the_packages_dds_profiles_file():
    env = ros_environment(17, base={'PATH': '/usr/bin'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and env['ROS_DOMAIN_ID'] == '17'
    assert Path(env[DDS_PROFILES_ENV]) == config_path('fastdds_discovery.xml')


@pytest.mark.parametrize('name', DDS_PROFILES_NAMES)
def test_a_profiles_file_of_the_callers_own_is_kept(name):
    env = ros_environment(base={name: '/etc/my_dds.xml'})
    assert env[name] == '/etc/my_dds.xml'
    assert DDS_PROFILES_ENV not in env or env[DDS_PROFILES_ENV] == '/etc/my_dds.xml'


def test_the_profiles_file_changes_discovery_timing_only():
    """Transports, locators and peers stay rmw_fastrtps's: LOCALHOST keeps DDS on loopback."""
    root = ElementTree.parse(config_path('fastdds_discovery.xml')).getroot()
    tags = {element.tag.split('}')[-1] for element in root.iter()}
    assert tags == {'profiles', 'participant', 'rtps', 'builtin', 'discovery_config',
                    'leaseAnnouncement', 'sec', 'nanosec'}
    announcement = root.find('.//{*}leaseAnnouncement')
    period = int(announcement.find('{*}sec').text) + \
        int(announcement.find('{*}nanosec').text) / 1e9
    assert 0.0 < period < 3.0        # Fast DDS's default period is 3 s


@pytest.mark.skipif(shutil.which('strace') is None, reason='needs strace')
def test_a_node_with_the_profile_sends_to_loopback_only(tmp_path):
    """Every datagram a publishing node sends (discovery included) goes to 127.0.0.1."""
    code = ('import time, rclpy\n'
            'from std_msgs.msg import String\n'
            'rclpy.init()\n'
            "node = rclpy.create_node('loopback_probe')\n"
            "pub = node.create_publisher(String, 'loopback_probe', 10)\n"
            'end = time.monotonic() + 1.5\n'
            'while time.monotonic() < end:\n'
            "    pub.publish(String(data='x'))\n"
            '    time.sleep(0.05)\n')
    trace = tmp_path / 'trace.txt'
    env = ros_environment(base=dict(os.environ))
    subprocess.run(['strace', '-f', '-qq', '-e', 'trace=sendto,sendmsg,sendmmsg', '-o',
                    str(trace), sys.executable, '-c', code], env=env, check=True, timeout=60)
    addresses = re.findall(r'inet_addr\("([0-9.]+)"\)', trace.read_text())
    assert addresses, 'no datagram seen: the probe did not trace the sends'
    assert set(addresses) == {'127.0.0.1'}

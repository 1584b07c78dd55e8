#!/usr/bin/env bash
# Deploys nao-camcal to a NAO V6 running stock NAO OS 2.8, over ssh as user nao: the NAO
# binary (cross/build-nao.sh), the config and the user unit systemd/nao-camcal-user.service
# (its comments have the layout; docs/nao-build.md the why). Then it reloads the nao user's
# systemd, enables and restarts the unit, and shows its status.
#
#   cross/deploy.sh ROBOT [--dry-run] [--bin FILE] [--config FILE] [--unit-dir DIR]
#
# On the robot (paths relative to nao's home, where ssh starts):
#   bin/nao-camcal                       the binary (ExecStart=%h/bin/nao-camcal)
#   .config/nao-camcal/nao-camcal.toml   the config: the repository default only where the
#                                        robot has none; --config FILE replaces it (the
#                                        previous one kept as .bak); offsets.toml next to it
#                                        is never touched
#   /nao/etc/systemd/user/nao-camcal.service   the unit, enabled into aldebaran.target
#   /nao/etc/systemd/user/nao-camcal-standalone.service   standalone mode's unit, not
#                                        enabled: started by hand with the framework stopped
# New files go up as *.new and are renamed into place, so the running service's binary is
# never written over; the new binary must print its version on the robot (it loads with the
# robot's glibc) before it replaces the old one.
#
# --dry-run prints every command (one line each, ready to paste) and runs none.
set -euo pipefail
cd "$(dirname "$0")/.."

usage="usage: cross/deploy.sh ROBOT [--dry-run] [--bin FILE] [--config FILE] [--unit-dir DIR]"
robot=""
dry_run=0
# The repository default config goes only onto a robot without one; a team config given
# with --config replaces the robot's (kept as .bak).
config_given=0
bin="target/nao/x86_64-unknown-linux-gnu/release/nao-camcal"
config="config/nao-camcal.toml"
unit="systemd/nao-camcal-user.service"
unit_dir="/nao/etc/systemd/user"
die() {
    echo "cross/deploy.sh: $*" >&2
    exit 2
}
while (($#)); do
    case "$1" in
    --dry-run) dry_run=1 ;;
    --bin | --config | --unit-dir)
        [ $# -ge 2 ] || die "$1 needs a value ($usage)"
        case "$1" in
        --bin) bin="$2" ;;
        --config)
            config="$2"
            config_given=1
            ;;
        --unit-dir) unit_dir="$2" ;;
        esac
        shift
        ;;
    -h | --help)
        echo "$usage"
        exit 0
        ;;
    -*) die "unknown option '$1' ($usage)" ;;
    *)
        [ -z "$robot" ] || die "one robot only, got '$robot' and '$1' ($usage)"
        robot="$1"
        ;;
    esac
    shift
done
[ -n "$robot" ] || die "which robot? ($usage)"
[[ "$robot" != *@* ]] || die "give the robot's host name or address without a user ('$robot'): the user is always nao"
if [ "$dry_run" -eq 0 ]; then
    [ -f "$bin" ] || die "no binary at $bin (build it with cross/build-nao.sh, or give --bin FILE)"
    [ -f "$config" ] || die "no config at $config (give --config FILE)"
fi

target="nao@$robot"
name="nao-camcal.service"
# `systemctl --user` over ssh needs the user manager's bus; a login without pam_systemd
# has no XDG_RUNTIME_DIR.
# shellcheck disable=SC2016 # expanded on the robot
user_bus='export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/run/user/$(id -u)}"'

# quote ARG: ARG as the shell reads it back (bare when safe, else in single quotes).
quote() {
    if [[ "$1" =~ ^[A-Za-z0-9_./:=@%+,-]+$ ]]; then
        printf '%s' "$1"
    else
        printf "'%s'" "${1//\'/\'\\\'\'}"
    fi
}
# run CMD ARGS...: prints the command; runs it unless --dry-run.
run() {
    local line="" a
    for a in "$@"; do line+="${line:+ }$(quote "$a")"; done
    if [ "$dry_run" -eq 1 ]; then
        echo "$line"
    else
        echo "+ $line"
        "$@"
    fi
}

cfg_dir=".config/nao-camcal"
run ssh "$target" "mkdir -p bin $cfg_dir $unit_dir"
run scp -q "$bin" "$target:bin/nao-camcal.new"
run scp -q "$config" "$target:$cfg_dir/nao-camcal.toml.new"
run scp -q "$unit" "$target:$unit_dir/$name.new"
# The standalone unit goes beside it, not enabled: it is started by hand with the
# framework stopped (README, "Standalone").
standalone="nao-camcal-standalone.service"
run scp -q "systemd/$standalone" "$target:$unit_dir/$standalone.new"
cfg="$cfg_dir/nao-camcal.toml"
if [ "$config_given" -eq 1 ]; then
    install_config="{ [ ! -f $cfg ] || cp -p $cfg $cfg.bak; } && mv -f $cfg.new $cfg"
else
    install_config="if [ -f $cfg ]; then rm -f $cfg.new && echo 'kept the robot config $cfg (replace it with --config FILE)'; else mv -f $cfg.new $cfg; fi"
fi
run ssh "$target" "chmod 0755 bin/nao-camcal.new && bin/nao-camcal.new --version && mv -f bin/nao-camcal.new bin/nao-camcal && $install_config && mv -f $unit_dir/$name.new $unit_dir/$name && mv -f $unit_dir/$standalone.new $unit_dir/$standalone"
# The status is shown whatever the restart did, and a failed restart fails the deploy.
restart=0
run ssh "$target" "$user_bus && systemctl --user daemon-reload && systemctl --user enable $name && systemctl --user restart $name" || restart=$?
run ssh "$target" "$user_bus && systemctl --user status --no-pager --lines=20 $name" || true
if [ "$restart" -ne 0 ]; then
    echo "cross/deploy.sh: $name did not (re)start on $robot (status above; journal: ssh $target journalctl --user -u $name)" >&2
    exit 1
fi

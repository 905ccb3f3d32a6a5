#!/bin/sh
# Usage: tools/check-disk.sh GIGABYTES WHAT
# Fails before a build that would run out of disk half-way (pip's "No space left on device" after
# minutes of downloads), saying how much the build needs and how much is free where it writes.
need_gb=$1
what=$2
free_kb=$(df -Pk . | awk 'NR == 2 { print $4 }')
free_gb=$((free_kb / 1048576))
if [ "$free_gb" -lt "$need_gb" ]; then
	echo "faea: building $what needs about $need_gb GB free on this disk; $free_gb GB are free ($(pwd))." >&2
	echo "      Free some space (e.g. 'make clean' in checkouts you no longer use) and run make again." >&2
	exit 1
fi

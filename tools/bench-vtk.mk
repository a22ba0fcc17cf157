# `make bench-vtk`: ivr's frame time against VTK's CPU ray caster
# (vtkFixedPointVolumeRayCastMapper, Debian's python3-vtk9 under xvfb-run) on
# the MRI brain at 1024x1024, one ivr rank on all cores; images, PSNR/SSIM and
# the table land in build/bench-vtk/ (tools/bench-vtk.sh; it installs
# python3-vtk9, xvfb and xauth when missing, and the datasets).
.PHONY: bench-vtk
bench-vtk: ivr ivr-compare ivr-convert
	sh tools/bench-vtk.sh

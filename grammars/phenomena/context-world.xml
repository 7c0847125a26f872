<!-- Context-aware perception (Manso et al. 2015, section 5): the robot in a
     room sees two obstacles it has not recognised yet (3 and 4). -->
<AGMModel>
	<symbol id="1" type="robot" />
	<symbol id="2" type="room" />
	<symbol id="3" type="obstacle" />
	<symbol id="4" type="obstacle" />
	<link src="1" dst="2" label="in" />
	<link src="3" dst="2" label="in" />
	<link src="4" dst="2" label="in" />
	<link src="1" dst="3" label="sees" />
	<link src="1" dst="4" label="sees" />
</AGMModel>

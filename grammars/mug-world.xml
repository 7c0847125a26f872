<!-- The paper's initial model (Figure 9): the robot, standing on the floor of
     a room it has not modelled yet. -->
<AGMModel>
	<symbol id="1" type="robot">
		<attribute key="name" value="robot" />
	</symbol>
	<symbol id="2" type="floor" />
	<link src="1" dst="2" label="in" />
</AGMModel>

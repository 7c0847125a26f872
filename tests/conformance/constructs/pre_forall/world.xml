<AGMModel>
	<symbol id="1" type="ta" x="100" y="0" />
	<symbol id="2" type="tb" x="200" y="0" />
	<symbol id="3" type="tb" x="300" y="0" />
	<symbol id="4" type="tc" x="400" y="0" />
	<symbol id="5" type="tc" x="500" y="0" />
	<link src="2" dst="4" label="lk" />
	<link src="2" dst="5" label="lk" />
	<link src="3" dst="4" label="lk" />
</AGMModel>
